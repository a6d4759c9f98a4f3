"""The sim's frame loop: what decides that a hold window's frames go to the vehicle in one call."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from sim.runner import even_gap


def _steps_one_at_a_time(step: int, k: int, n: int, frame_us: int, boot_us: int, dt: float) -> int:
    """The rule as a list: each frame's step as `Vehicle.advance` rounds its flight time."""
    steps = [step] + [round(((k + i) * frame_us - boot_us) / 1e6 / dt) for i in range(n)]
    gaps = {steps[i + 1] - steps[i] for i in range(n)}
    return gaps.pop() if len(gaps) == 1 and min(gaps) > 0 else 0


@settings(deadline=None, max_examples=2000)
@given(k=st.integers(0, 10**8), n=st.integers(2, 8), frame_us=st.sampled_from([5000, 4000, 2500, 5001, 3333]),
       boot_us=st.sampled_from([0, 2_000_000, 1_995_000, 1_234_567]),
       dt=st.sampled_from([0.001, 0.0005, 0.002, 0.0007, 1 / 3000]), behind=st.integers(-3, 10))
def test_a_window_needs_the_same_positive_number_of_steps_before_each_frame(
        k: int, n: int, frame_us: int, boot_us: int, dt: float, behind: int) -> None:
    step = round((k * frame_us - boot_us) / 1e6 / dt) - behind  # the vehicle's now, before frame k
    want = _steps_one_at_a_time(step, k, n, frame_us, boot_us, dt)
    assert even_gap(step, k, n, frame_us, boot_us, dt) == want


def test_an_uneven_grid_has_no_window() -> None:
    assert even_gap(0, 1, 4, 5000, 0, 0.001) == 5
    assert even_gap(0, 1, 4, 5000, 0, 0.003) == 0  # 5 ms frames on a 3 ms grid: 2, 3, 2, 2 steps
    assert even_gap(5, 1, 4, 5000, 0, 0.001) == 0  # the vehicle already at frame 1's step
