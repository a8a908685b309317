"""Lee, Leok and McClamroch's geometric SE(3) controller, the yardstick of benchmarks/bench_tracking.py.

``control`` is the law in plain Python; ``adapter`` makes it an FMU once
staged with the project's references and FMI plumbing (see bench_tracking.py).
"""
