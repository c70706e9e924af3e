#!/usr/bin/env python3
"""Benchmark of the plant FMU (shimmy_fmu) against the Python model, side by side in one run.

(a) the model step inside the FMU: one fmi2DoStep over 10 s (10 000 RK4 steps of 1 ms)
    against the Python model's compiled integrator (Simulator.advance) over the same 10 s.
    Target: FMU step <= 1.5x the Python model's (the same C-like code, built with cc -O2).
(b) a 1 kHz co-simulation as a rig's master runs it: fmi2DoStep of 1 ms and one output read
    per step through fmpy (ctypes), against the Python model stepped period by period
    (Simulator.advance of one step). Target: <= 2x the Python loop. Printed: steps per
    second (real time needs 1000).

Each figure is the min and median of --repeat runs. Exits 1 when a target is missed.

Run: python bench/bench_fmu.py [--repeat N]
"""

import argparse
from pathlib import Path
import sys
import tempfile

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import timed  # noqa: E402 (before numpy: one thread per process)
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from targets import Targets  # noqa: E402

from shimmy_ros.core.fmu import build  # noqa: E402
from shimmy_ros.core.physics.integrate import Simulator  # noqa: E402
from shimmy_ros.core.physics.parameters import load_parameters  # noqa: E402

SPEED = 15.0


class Slave:
    """A fresh FMU instance at SPEED for each run."""

    def __init__(self, path):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.refs = {v.name: v.valueReference for v in self.md.modelVariables}

    def start(self):
        fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                        modelIdentifier=build.MODEL_IDENTIFIER, instanceName='bench')
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([self.refs['forward_speed']], [SPEED])
        fmu.exitInitializationMode()
        return fmu


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=5, help='runs per figure (default 5)')
    args = parser.parse_args(argv)
    params = load_parameters()
    targets = Targets('bench_fmu')

    with tempfile.TemporaryDirectory() as tmp:
        slave = Slave(build.build_fmu(params, Path(tmp) / 'gear.fmu'))

        def fmu_block():
            fmu = slave.start()
            fmu.doStep(0.0, 10.0)
            fmu.freeInstance()

        def python_block():
            sim = Simulator(params, dt_s=1e-3)
            sim.disturb(1e-3)
            sim.advance(10000, SPEED)

        psi = slave.refs['psi']

        def fmu_loop():
            fmu = slave.start()
            t = 0.0
            for _ in range(2000):
                fmu.doStep(t, 1e-3)
                fmu.getReal([psi])
                t += 1e-3
            fmu.freeInstance()

        def python_loop():
            sim = Simulator(params, dt_s=1e-3)
            sim.disturb(1e-3)
            for _ in range(2000):
                sim.advance(1, SPEED)
                float(sim.state[0])

        fb, pb = timed(fmu_block, args.repeat), timed(python_block, args.repeat)
        print(f'(a) 10 000 steps in one call: FMU {fb[0] * 1e5:.1f} / {fb[1] * 1e5:.1f} us, '
              f'Python model {pb[0] * 1e5:.1f} / {pb[1] * 1e5:.1f} us per 1000 steps '
              '(min / median)')
        targets.check('FMU step / Python model step (median)', fb[1] / pb[1], '<=', 1.5)
        fl, pl = timed(fmu_loop, args.repeat), timed(python_loop, args.repeat)
        print(f'(b) 1 kHz co-simulation through fmpy: {2000 / fl[1]:.0f} steps/s; Python model '
              f'stepped one at a time: {2000 / pl[1]:.0f} steps/s (median)')
        targets.check('FMU loop / Python loop (median)', fl[1] / pl[1], '<=', 2.0)
    return targets.report()


if __name__ == '__main__':
    sys.exit(main())
