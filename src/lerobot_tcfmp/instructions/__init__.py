"""The instructions a text-conditioned policy knows: paraphrase tables for training and the guard for
instructions far from all of them."""
