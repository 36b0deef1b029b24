"""RGB frames from MuJoCo's offscreen renderer (OSMesa on a headless machine)."""

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs, step_mdp

from tamprl.data import buffers as B
from tamprl.data import keys
from tamprl.data.collection import SupervisionCollector
from tamprl.domains.pickplace2d.config import PickPlace2DConfig
from tamprl.domains.pickplace2d.env import PickPlace2DEnv
from tamprl.rendering import RenderUnavailable, osmesa_available

pytestmark = pytest.mark.skipif(not osmesa_available(), reason="needs libOSMesa (apt-get install libosmesa6)")


def _env(**kw):
    try:
        return PickPlace2DEnv(2, seed=3, pixels=True, **kw)
    except RenderUnavailable as exc:  # libOSMesa present but unusable: say why
        pytest.fail(str(exc))


def test_pixels_spec_and_frames_follow_the_state():
    env = _env()
    check_env_specs(env)
    td = env.reset(env.reset().empty().set(keys.PROBLEM_SEED, torch.tensor([11])))
    frame = td[keys.PIXELS]
    assert frame.shape == (80, 80, 3) and frame.dtype == torch.uint8
    assert frame.float().std() > 10  # walls, floor, targets, objects: not a blank image
    # the robot drives to the right: the frame changes, and only where the robot was or is
    cur = td
    for _ in range(15):
        cur = step_mdp(env.step(cur.set(keys.ACTION, torch.tensor([1.0, 0.0, 0.0, -1.0]))))
    diff = (cur[keys.PIXELS].int() - frame.int()).abs().sum(-1)
    assert 0 < (diff > 30).float().mean() < 0.2
    # a re-rendered identical state gives the identical frame
    assert torch.equal(torch.from_numpy(env.render()), cur[keys.PIXELS])
    env.close()


def test_pixel_size_and_collected_frames_reach_the_buffers():
    env = _env(pixel_size=32)
    assert env.reset()[keys.PIXELS].shape == (32, 32, 3)
    env.close()
    task, motion = B.make_buffer(1000), B.make_buffer(1000)
    with SupervisionCollector("pickplace2d", PickPlace2DConfig(objects=1), seed=2, pixels=True, pixel_size=32) as c:
        stats = c.collect(1, task, motion, progress=False)
    assert stats.kept > 0 and len(motion) == stats.kept
    frames = motion[: stats.kept][keys.PIXELS]
    assert frames.shape == (stats.kept, 32, 32, 3) and frames.dtype == torch.uint8
    assert len(np.unique(frames.reshape(stats.kept, -1).numpy(), axis=0)) > stats.kept // 4
