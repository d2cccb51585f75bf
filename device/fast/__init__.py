"""Compiled fast path for virtual (no-wait) trials: the whole servo step in one numba kernel.

kinematics.py  the Omni's three-joint chain (parameters read from the URDF through Pinocchio): FK,
               Jacobian, mass matrix, bias, forward dynamics — checked against Pinocchio in the tests
kernel.py      the servo step (encoders … recording) over a whole trial or a chunk, task flows included
runner.py      Python side: pack a task/subject into the kernel's arrays and run a trial
"""
