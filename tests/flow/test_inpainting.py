"""RTC's inpainting guidance (`flow/inpainting.py`): prefix weights, the guided velocity, its composition with
CFG, and equality with LeRobot's own RTC where LeRobot has it (0.7)."""

import importlib.util

import pytest
import torch

from lerobot_tcfmp.flow import guidance, inpainting, solvers

HAS_LEROBOT_RTC = importlib.util.find_spec("lerobot.policies.rtc") is not None


@pytest.mark.parametrize("schedule", inpainting.SCHEDULES)
def test_prefix_weights_shape_and_the_certain_prefix(schedule):
    w = inpainting.prefix_weights(delay=3, execution_horizon=8, length=15, schedule=schedule)
    assert w.shape == (15,)
    assert torch.all(w[:3] == 1.0)  # the actions that run before the chunk arrives are matched fully
    assert torch.all(w[8:] == 0.0)  # nothing beyond the execution horizon is constrained
    assert torch.all((w >= 0) & (w <= 1))


def test_linear_weights_ramp_down_between_delay_and_horizon():
    w = inpainting.prefix_weights(delay=2, execution_horizon=6, length=8, schedule="LINEAR")
    torch.testing.assert_close(w, torch.tensor([1.0, 1.0, 0.8, 0.6, 0.4, 0.2, 0.0, 0.0]))


def test_bad_schedule_and_arguments_are_refused():
    with pytest.raises(ValueError, match="Unknown RTC prefix schedule"):
        inpainting.prefix_weights(1, 4, 8, schedule="linear")
    with pytest.raises(ValueError, match=">= 0"):
        inpainting.prefix_weights(-1, 4, 8)
    with pytest.raises(ValueError, match="max_guidance_weight"):
        inpainting.inpainting_velocity(lambda x, t: x, torch.zeros(1, 4, 2), torch.ones(4), 0.0)


def test_guidance_weight_is_capped_and_symmetric():
    assert float(inpainting.guidance_weight(torch.tensor(0.0), 5.0)) == 5.0
    assert float(inpainting.guidance_weight(torch.tensor(1.0), 5.0)) == 5.0
    assert float(inpainting.guidance_weight(torch.tensor(0.5), 5.0)) == pytest.approx(2.0)
    assert float(inpainting.guidance_weight(torch.tensor(0.2), 100.0)) == pytest.approx(
        float(inpainting.guidance_weight(torch.tensor(0.8), 100.0))
    )


def test_no_target_returns_the_velocity_itself():
    def v(x, t):
        return 2 * x + t

    assert inpainting.inpainting_velocity(v, None, torch.ones(4), 10.0) is v


def test_zero_weights_leave_the_sampler_unchanged():
    torch.manual_seed(0)
    x0 = torch.randn(3, 6, 2)

    def v(x, t):
        return torch.sin(x) - t

    plain = solvers.integrate(v, x0, num_steps=10)
    guided = inpainting.inpainting_velocity(v, torch.randn(3, 6, 2), torch.zeros(6), 10.0)
    torch.testing.assert_close(solvers.integrate(guided, x0, num_steps=10), plain, rtol=0, atol=0)


def test_guidance_pulls_the_weighted_prefix_to_the_target():
    """A velocity that ignores the target lands elsewhere; with RTC the weighted positions land on the target,
    the unweighted ones where they would have landed without it."""
    torch.manual_seed(0)
    x0 = torch.randn(1, 8, 2)
    target = torch.full((1, 8, 2), 3.0)
    weights = inpainting.prefix_weights(delay=2, execution_horizon=4, length=8, schedule="ZEROS")

    def v(x, t):
        return torch.zeros_like(x)  # stays at the noise

    out = solvers.integrate(inpainting.inpainting_velocity(v, target, weights, 10.0), x0, num_steps=50)
    assert (out[0, :2] - 3.0).abs().max() < 0.05
    torch.testing.assert_close(out[0, 2:], x0[0, 2:])


def test_the_correction_composes_with_cfg_in_either_order():
    """RTC on the CFG-combined velocity equals CFG of the two RTC-corrected branches (affine in v)."""
    torch.manual_seed(0)
    x, t = torch.randn(2, 6, 3), torch.tensor(0.3)
    target, weights = torch.randn(2, 6, 3), inpainting.prefix_weights(2, 5, 6)

    def v_cond(x, t):
        return torch.tanh(x) + t

    def v_null(x, t):
        return 0.5 * x - t

    w = 5.0

    def cfg(x, t):
        return guidance.combine(v_null(x, t), v_cond(x, t), w)

    rtc_of_cfg = inpainting.inpainting_velocity(cfg, target, weights, 10.0)(x, t)
    cfg_of_rtc = guidance.combine(
        inpainting.inpainting_velocity(v_null, target, weights, 10.0)(x, t),
        inpainting.inpainting_velocity(v_cond, target, weights, 10.0)(x, t),
        w,
    )
    torch.testing.assert_close(rtc_of_cfg, cfg_of_rtc)


@pytest.mark.skipif(not HAS_LEROBOT_RTC, reason="LeRobot 0.6.1 has no RTC (lerobot.policies.rtc)")
@pytest.mark.parametrize("schedule", inpainting.SCHEDULES)
def test_equal_to_lerobots_rtc_processor(schedule):
    """LeRobot's RTC (noise at time 1, velocity pointing to the noise) at time 1 - t, with its velocity -v,
    gives -v_rtc: the same correction in the opposite convention."""
    from lerobot.configs.types import RTCAttentionSchedule
    from lerobot.policies.rtc.configuration_rtc import RTCConfig
    from lerobot.policies.rtc.modeling_rtc import RTCProcessor

    torch.manual_seed(0)
    delay, horizon, length, beta = 3, 10, 15, 7.0
    processor = RTCProcessor(
        RTCConfig(
            execution_horizon=horizon,
            max_guidance_weight=beta,
            prefix_attention_schedule=RTCAttentionSchedule[schedule],
        )
    )
    weights = inpainting.prefix_weights(delay, horizon, length, schedule)
    torch.testing.assert_close(weights, processor.get_prefix_weights(delay, horizon, length))
    x, leftover = torch.randn(2, length, 4), torch.randn(2, length, 4)

    def v(x, t):
        return torch.tanh(x) * (1 + t)

    for t in (0.0, 0.1, 0.5, 0.9):
        ours = inpainting.inpainting_velocity(v, leftover, weights, beta)(x, torch.tensor(t))
        theirs = processor.denoise_step(
            x, leftover, delay, 1 - t, lambda x_t, t=t: -v(x_t, torch.tensor(t)), execution_horizon=horizon
        )
        torch.testing.assert_close(ours, -theirs)
