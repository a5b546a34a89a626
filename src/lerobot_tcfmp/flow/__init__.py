"""Flow matching maths: probability path, ODE solvers, classifier-free guidance."""
