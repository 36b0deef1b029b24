"""Generated PDDL instances shared by the task-planner tests (no tests here)."""

from tamprl.task import generators as gen

SOLVABLE = {
    **{f"bw{n}-s{s}": gen.blocksworld(n, s) for n in (3, 5, 8, 10, 12) for s in (0, 1)},
    "bw15-s0": gen.blocksworld(15, 0),
    "bw15-s1": gen.blocksworld(15, 1),
    "bw20-s2": gen.blocksworld(20, 2),
    "bw20-s3": gen.blocksworld(20, 3),
    **{f"gripper{n}-s{s}": gen.gripper(n, s) for n in (2, 4, 6) for s in (0, 1)},
    "logistics-2x2": gen.logistics(2, 2, 1, 2, seed=0),
    "logistics-3x4": gen.logistics(3, 4, 1, 2, seed=1),
    "logistics-3x6": gen.logistics(3, 6, 2, 3, seed=2),
}

UNSOLVABLE = {
    "bw-cycle4": gen.unsolvable_blocksworld(4, 0),
    "bw-cycle5": gen.unsolvable_blocksworld(5, 1),
    "gripper-twice2": gen.unsolvable_gripper(2, 0),
    "gripper-twice3": gen.unsolvable_gripper(3, 1),
}
