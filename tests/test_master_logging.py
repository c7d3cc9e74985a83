"""The master's FMU log survives other fmpy users in the same process.

fmpy's logger proxy (``fmpy.logging.addLoggerProxy``) formats a message and hands it to one
process-wide target, the logger registered last; ``fmpy.simulate_fmu(..., logger=f)``
registers ``f`` and drops it when it returns. A master whose callbacks went through that
proxy then sent its instances' messages into freed memory: a message at set-up (every FMU
logs its runtime variant at instantiation) made the next fmi2Instantiate segfault in a full
test run, after an earlier test had simulated an FMU with its own logger.
"""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import gc, sys
import fmpy
from cranefmu.cosim.checks import read_model_description
from cranefmu.cosim.slave import Slave, extracted_folder
from cranefmu.cosim.system import FmuSpec

path = sys.argv[1]

def master_log(k):
    s = Slave(FmuSpec(f"drive{k}", path), read_model_description(path),
              extracted_folder(path))
    s.instantiate(0.0, 1.0)
    s.enter_init()
    s.exit_init()
    s.close()
    return list(s.log)

first = master_log(0)
other = []
fmpy.simulate_fmu(path, stop_time=0.01, debug_logging=True,
                  logger=lambda *args: other.append(args))
gc.collect()  # simulate_fmu's logger and its ctypes thunk are gone now
later = [master_log(k) for k in (1, 2, 3)]
print(len(other))
print(repr(first))
print(repr(later))
"""


def test_master_log_after_another_fmpy_logger_was_dropped(fmu_paths) -> None:
    res = subprocess.run([sys.executable, "-c", SCRIPT, str(fmu_paths["Drive"])],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, (res.returncode, res.stderr[-3000:])  # was -11 (SIGSEGV)
    n_other, first, later = res.stdout.strip().splitlines()[-3:]
    first_log, later_logs = eval(first), eval(later)  # noqa: S307 (our own repr output)
    # Each message reaches its own instance's log, none the other caller's logger.
    for log in (first_log, *later_logs):
        assert any(m.startswith("[ok] runtime ") for m in log), log
    assert int(n_other) >= 1  # simulate_fmu's own instance logged to its own logger
