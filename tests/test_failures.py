"""Failure analysis of a learned 2D policy (tools/failures_2d.py) on real rollouts of a
shipped checkpoint: seeds whose failures were inspected by hand."""

import json
import subprocess
import sys


def test_failures_tool_names_how_known_episodes_fail():
    # Seeds 2000075-2000077 with the shipped 2-object tamp-feedback policy: 75 pushes
    # both objects into the wall on its way to the first and never grasps it; 76
    # succeeds; 77 flips between placing the first object and going for the second.
    out = subprocess.run([sys.executable, "tools/failures_2d.py", "assets/checkpoints/pickplace2d/2obj-tamp-early.pt",
                          "--episodes", "3", "--seed", "2000075", "--json"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert abs(res["success_rate"] - 1 / 3) < 1e-9
    by_seed = {f["seed"]: f for f in res["failed"]}
    assert set(by_seed) == {2000075, 2000077}
    assert by_seed[2000075]["category"] == "stuck in moveto-and-grasp" and "pushed" in by_seed[2000075]["flags"]
    assert by_seed[2000075]["placed_at_end"] == 0
    assert by_seed[2000077]["category"] == "dithering" and by_seed[2000077]["placed_at_end"] == 1
    # 75 ends against the wall without moving; 77 is still flipping (and moving) at the end
    assert "stood still at the end" in by_seed[2000075]["flags"]
    assert "stood still at the end" not in by_seed[2000077]["flags"]
    assert res["categories"] == {"stuck in moveto-and-grasp": 1, "dithering": 1}
    assert "stuck in moveto-and-grasp" in out.stdout and "% of failed" in out.stdout


def test_failures_tool_refuses_a_flat_policy(tmp_path):
    import torch

    from tamprl.recipes import Recipe
    from tamprl.train import build_policy

    r = Recipe(objects=1)
    r.policy.kind = "flat"
    ck = tmp_path / "flat.pt"
    torch.save({"recipe": r.to_dict(), "policy": build_policy(r).state_dict()}, ck)
    out = subprocess.run([sys.executable, "tools/failures_2d.py", str(ck), "--episodes", "1"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode != 0 and "only hierarchical checkpoints" in out.stderr


def test_failures_tool_says_whose_fault_a_stuck_transfer_is():
    # Shipped 5-object policy, seeds 2000019-2000025 (inspected by hand): in 19 the
    # object sits 0.02 from its target (transfer done) and π_hi never switches to place;
    # 22 flips the transfer's object slot between two objects; in 24 π_lo stalls 1.0
    # short of the target, in 25 0.29 short; 20, 21 and 23 succeed.
    out = subprocess.run([sys.executable, "tools/failures_2d.py", "assets/checkpoints/pickplace2d/5obj-tamp-early.pt",
                          "--episodes", "7", "--seed", "2000019", "--json"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    by_seed = {f["seed"]: f for f in res["failed"]}
    assert set(by_seed) == {2000019, 2000022, 2000024, 2000025}
    assert by_seed[2000022]["category"] == "dithering" and by_seed[2000022]["detail"] is None
    assert by_seed[2000019]["detail"] == "at the target, no switch to place" and by_seed[2000019]["gap_to_target"] < 0.1
    for seed in (2000024, 2000025):
        assert by_seed[seed]["category"] == "stuck in transfer"
        assert by_seed[seed]["detail"] == "stopped short of the target" and by_seed[seed]["gap_to_target"] > 0.1
    assert res["transfer_details"] == {"at the target, no switch to place": 1, "stopped short of the target": 2}
    # 24 and 25 stand where they stalled; 22 flips between objects and keeps moving
    assert all("stood still at the end" in by_seed[s]["flags"] for s in (2000024, 2000025))
    assert "stood still at the end" not in by_seed[2000022]["flags"]
    # 19 carries can1 to targ7, which is not can1's target: π_hi's target slot is wrong
    assert "carried an object to a wrong target" in by_seed[2000019]["flags"]
    assert not any("carried an object to a wrong target" in by_seed[s]["flags"] for s in (2000022, 2000024, 2000025))


def test_failures_tool_takes_held_out_goal_sizes():
    # The shipped full-goal 5-object policy, given goals that name 2 of the objects
    # (seeds 2000000-2000001, inspected): both fail, each goal naming 2 objects.
    tool = [sys.executable, "tools/failures_2d.py", "assets/checkpoints/pickplace2d/5obj-tamp-early.pt"]
    out = subprocess.run([*tool, "--episodes", "2", "--seed", "2000000", "--goal-sizes", "2", "--json"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["goal_sizes"] == [2] and res["success_rate"] == 0.0
    assert [f["goal_objects"] for f in res["failed"]] == [2, 2]
    assert "goal sizes 2" in out.stdout
    out = subprocess.run([*tool, "--episodes", "1", "--goal-sizes", "6"], capture_output=True, text=True, timeout=120)
    assert out.returncode != 0 and "--goal-sizes 6: sizes must lie in 1..5" in out.stderr


def test_failures_tool_replans_from_where_a_failed_episode_ended():
    # The held-proximity 5-object policy, seeds 2000020-2000025 (4 succeed): 2000020
    # stands still before re-grasping can3, and the solver plans from there and the
    # plan works in MuJoCo; 2000025 stands still too, but after refinement failures
    # have named obstructions FF finds no task plan: a dead end for the teacher too.
    out = subprocess.run([sys.executable, "tools/failures_2d.py", "assets/checkpoints/pickplace2d/5obj-task.pt",
                          "--episodes", "6", "--seed", "2000020", "--replan", "--json"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert {f["seed"]: f["replan"] for f in res["failed"]} == {2000020: "solved and executed", 2000025: "no task plan"}
    assert res["replan"] == {"solved and executed": 1, "no task plan": 1}
    assert "(replan from the end) no task plan" in out.stdout


def test_paired_tool_compares_arms_on_the_same_seeds(tmp_path):
    # The matched 5-object arms without task feedback on seeds 2000023-2000028: motion
    # feedback fails 2000028, no feedback 2000025 and 2000028 (test_learning holds these).
    files = {}
    for arm in ("motion", "nofeedback"):
        out = subprocess.run([sys.executable, "tools/failures_2d.py", f"assets/checkpoints/pickplace2d/5obj-{arm}.pt",
                              "--episodes", "6", "--seed", "2000023", "--json"], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        files[arm] = tmp_path / f"{arm}.json"
        files[arm].write_text(out.stdout)
    tool = [sys.executable, "tools/paired_2d.py"]
    out = subprocess.run([*tool, f"motion={files['motion']}", f"none={files['nofeedback']}"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    # 1 fails under both, 0 only under motion, 1 only under none: +1/6, paired se sqrt(5/216)
    assert out.stdout.split()[-8:] == ["motion", "none", "1", "0", "1", "16.67", "15.21", "1.10"]
    # another block of seeds is not the same problems
    moved = tmp_path / "moved.json"
    res = json.loads(files["nofeedback"].read_text().strip().splitlines()[-1])
    moved.write_text(json.dumps({**res, "seed": 2000100}))
    out = subprocess.run([*tool, f"motion={files['motion']}", f"none={moved}"], capture_output=True, text=True, timeout=60)
    assert out.returncode != 0 and "a paired comparison needs the same problems" in out.stderr
