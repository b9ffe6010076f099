"""Time of `make setup` when everything is already in place (issue goal: under 15 s)."""
import os
import subprocess
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


def main():
    runs = []
    for _ in range(3):
        t = time.perf_counter()
        subprocess.run(["bash", "scripts/setup.sh"], cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        runs.append(time.perf_counter() - t)
    print(f"setup bench: scripts/setup.sh with everything installed, 3 runs: "
          f"{', '.join(f'{r:.2f} s' for r in runs)} (goal < 15 s)")


if __name__ == "__main__":
    main()
