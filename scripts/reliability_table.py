"""Run each bad input of `docs/reliability.md` through the installed `jaxgear` command, in a
fresh process, and print the table rows (the command, the first line it prints on stderr,
its exit code). Usage: `python scripts/reliability_table.py > rows.md`."""

import json
import subprocess
import sys
import tempfile
from pathlib import Path


JAXGEAR = str(Path(sys.executable).with_name("jaxgear"))
P = ["--preset", "zhang2025"]
SWEEP = ["sweep", "speed", "3000", "4000", "--points", "2", *P]


def cases(tmp: Path):
    yield ["simulate", *P, "--speed", "0"]
    yield ["simulate", *P, "--speed", "-100"]
    yield ["simulate", *P, "--speed", "1e9"]
    yield ["simulate", *P, "--set", "backlash=-1e-5"]
    yield ["simulate", *P, "--set", "mesh_damping_ratio=-0.1"]
    yield ["simulate", *P, "--set", "bearing_damping_ratio=-0.03"]
    yield ["simulate", *P, "--set", "bearing_stiffness=6e8,6e8,0,1.5e7"]
    yield ["simulate", *P, "--set", "bearing_stiffness=6e8,6e8,1.5e7"]
    yield ["simulate", *P, "--set", "smoothing_width=0"]
    yield ["simulate", *P, "--set", "kept_periods=20"]
    yield ["simulate", *P, "--set", "rtol=0"]
    yield ["simulate", *P, "--set", "dead_zone=soft"]
    yield ["simulate", *P, "--set", "speed=nan"]
    yield ["simulate", *P, "--set", "torque=abc"]
    yield ["simulate", *P, "--set", "backlsh=1"]
    yield ["tvms", *P, "--set", "speed=0"]
    yield ["tvms", *P, "--set", "helix_angle=50deg"]
    yield ["tvms", *P, "--set", "normal_pressure_angle=40deg"]
    yield ["tvms", *P, "--set", "pinion.teeth=4"]
    yield ["tvms", *P, "--set", "gear.bore_radius=0.06"]
    yield ["tvms", *P, "--set", "pinion.poisson_ratio=0.6"]
    yield ["modes", *P, "--set", "pinion.mass=0"]
    yield ["modes", *P, "--out", str(tmp)]
    yield ["sweep", "speed", "3000", "nan", *P]
    yield ["sweep", "speed", "0", "4000", *P]
    yield ["sweep", *P, "backlash", "--", "-1e-5", "1e-5"]  # `--`: a negative START
    yield ["simulate", *P, "--bogus"]  # click's own usage error
    yield [*SWEEP, "--out", "/no/such/dir/s.nc"]
    yield [*SWEEP, "--out", str(tmp / "s.nc"), "--plot", str(tmp / "s.txt")]
    yield [*SWEEP, "--out", str(tmp / "old.nc")]  # a store from another version
    yield [*SWEEP, "--out", str(tmp / "busy.nc")]  # a store in use
    yield ["optimize", *P, "--speeds", "nan,9000"]
    yield ["optimize", *P, "--bounds", "backlash=-1e-5:1e-5"]
    yield ["modes", *P, "--set", "smoothing_width=1e-6", "--out", str(tmp / "c.png")]


def main() -> None:
    from jaxgear._sweep_store import SweepStore

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = SweepStore(tmp / "old.nc.chunks")
        old.open({"spec": "any"})
        old.release()
        manifest = json.loads(old.manifest_path.read_text())
        old.manifest_path.write_text(json.dumps({**manifest, "jaxgear_version": "0.0.9"}))
        busy = SweepStore(tmp / "busy.nc.chunks")
        busy.open({"spec": "any"})  # held until the end: another process is "running" it
        print("| command | prints (stderr) | exit code |")
        print("|---|---|---|")
        for args in cases(tmp):
            done = subprocess.run([JAXGEAR, *args], capture_output=True, text=True, timeout=600)
            lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
            first = lines[0] if lines else ""
            shown = " ".join(args).replace(str(tmp), "DIR")
            message = first.replace(str(tmp), "DIR").replace("|", "\\|")
            print(f"| `jaxgear {shown}` | `{message}` | {done.returncode} |", flush=True)
        busy.release()


if __name__ == "__main__":
    main()
