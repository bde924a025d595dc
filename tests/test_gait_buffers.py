import math

import torch

from envs.mdp import gait
from envs.mdp.buffers import FrameStack, LagBuffer


def test_stance_mask_double_and_single_support():
    p = torch.tensor([0.0, 0.04, 0.06, 0.3, 0.46, 0.5, 0.54, 0.56, 0.8, 0.96])
    m = gait.stance_mask(p, ds_fraction=0.2)
    expected = [[1, 1], [1, 1], [1, 0], [1, 0], [1, 1], [1, 1], [1, 1], [0, 1], [0, 1], [1, 1]]
    assert m.tolist() == expected


def test_double_support_windows_are_equal_and_mirror_half_a_cycle_on():
    # 40 control steps per 0.8 s cycle: the 0.2 DS share is 4 steps per window, [-h, h) and [0.5-h, 0.5+h)
    steps = torch.arange(1001)
    m = gait.stance_mask(gait.step_phase(steps, 0.02, 0.8), 0.2)
    ds = (m.sum(dim=1) == 2).view(-1)[:1000].view(25, 40)
    assert (ds.nonzero()[:, 1].view(25, 8) == torch.tensor([0, 1, 18, 19, 20, 21, 38, 39])).all()  # every cycle
    assert torch.equal(m[20:], m[:-20].flip(1))  # half a cycle on, the legs swap


def test_clock_and_phase():
    t = torch.tensor([0.0, 0.2, 0.8, 1.0])
    p = gait.gait_phase(t, 0.8)
    assert torch.allclose(p, torch.tensor([0.0, 0.25, 0.0, 0.25]), atol=1e-6)
    c = gait.clock(torch.tensor([0.25]))
    assert torch.allclose(c, torch.tensor([[1.0, math.cos(math.pi / 2)]]), atol=1e-6)


def test_quintic_swing_reference():
    # right foot swings for p in [0.05, 0.45]: apex H at the middle, 0 at both ends, 0 in stance
    h = gait.swing_height_target(torch.tensor([0.05, 0.25, 0.45, 0.15, 0.75, 0.3]), 0.2, 0.1)
    assert torch.allclose(h[:3, 1], torch.tensor([0.0, 0.1, 0.0]), atol=1e-6)
    # u = 0.25 -> tau = 0.5 -> quintic(0.5) = 0.5
    assert abs(h[3, 1].item() - 0.05) < 1e-6
    assert abs(h[4, 0].item() - 0.1) < 1e-6  # left foot apex at p = 0.75
    assert h[:3, 0].abs().max() == 0.0  # left foot stands while the right swings
    # zero slope at the ends: a small step near the start changes the height by O(eps^3)
    eps = 1e-3
    assert gait.quintic_rise(torch.tensor(eps)).item() < 20 * eps**3


def test_hold_still_stops_the_clock_at_its_start_for_standing_commands_only():
    """``gait.hold_still``: row 0 of the table where the planar norm and |yaw rate| are both <= the
    threshold (the boundary stands), the running row for a walk, a sidestep and a turn in place."""
    table = gait.gait_table(41, 0.02, 0.8, 0.2, 0.1, "cpu")
    assert table[0].tolist() == [0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0]  # phase 0, both feet down, clock (0, 1)
    rows = table[[10, 10, 10, 10, 30, 10]]  # single support: left stands at 10, right at 30
    commands = torch.tensor(
        [[0.0, 0.0, 0.0], [0.06, 0.08, 0.1], [0.5, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, -0.11]]
    )
    out = gait.hold_still(rows, table[0], commands, 0.1)
    assert torch.equal(out[:2], table[[0, 0]])  # standing; |(0.06, 0.08)| = 0.1 is on the boundary
    assert torch.equal(out[2:], rows[2:])
    assert out[2, 1:3].tolist() == [1.0, 0.0] and out[4, 1:3].tolist() == [0.0, 1.0]


def test_lag_buffer_delays_by_sampled_steps():
    b = LagBuffer(6, 3, 1, "cpu")
    for t in range(10):
        b.push(torch.full((3, 1), float(t)))
    out = b.get(torch.tensor([0, 2, 5]))
    assert out.squeeze(-1).tolist() == [9.0, 7.0, 4.0]
    b.push(torch.arange(6, dtype=torch.float32).view(2, 3, 1) + 100)  # two samples at once
    assert b.get(torch.tensor([0, 1, 2])).squeeze(-1).tolist() == [103.0, 101.0, 9.0]
    b.fill(torch.tensor([True, False, False]), torch.full((3, 1), -1.0))
    assert b.get(torch.tensor([4, 4, 4])).squeeze(-1).tolist() == [-1.0, 7.0, 7.0]


def test_frame_stack_order_and_reset():
    s = FrameStack(3, 2, 2, "cpu")
    no = torch.tensor([False, False])
    s.push(torch.ones(2, 2), torch.tensor([True, True]))
    s.push(torch.full((2, 2), 2.0), no)
    out = s.push(torch.full((2, 2), 3.0), torch.tensor([False, True]))
    assert out[0].tolist() == [1, 1, 2, 2, 3, 3]  # oldest first
    assert out[1].tolist() == [3, 3, 3, 3, 3, 3]  # reset env: all frames = current


def test_lag_buffer_get_many_equals_get_per_delay_row():
    buf = LagBuffer(5, 3, 2, "cpu")
    for i in range(7):
        buf.push(torch.full((3, 2), float(i)) + torch.arange(3.0)[:, None] * 10)
    delays = torch.tensor([[0, 1, 4], [2, 3, 0]])
    many = buf.get_many(delays)
    assert many.shape == (2, 3, 2)
    for k in range(2):
        assert torch.equal(many[k], buf.get(delays[k]))
    assert many[0, 2, 0].item() == 20 + 6 - 4  # world 2, 4 pushes ago
