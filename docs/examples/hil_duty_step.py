"""A duty step on the QArm's base, written against Quanser's HIL Python API (as Quanser's own QArm
class calls it). On the real arm as it is; on the twin board by replacing the two `quanser.hardware`
import lines with:

    from qarm_sim.hil.twin_board import HIL, HILError, MAX_STRING_LENGTH, Clock, BufferOverflowMode

Usage: python hil_duty_step.py [duty] [seconds]   (defaults 0.1 and 1.0; keep the duty small on the arm)
"""

import sys

import numpy as np
from quanser.hardware import HIL, MAX_STRING_LENGTH, Clock, HILError
from quanser.hardware.enumerations import BufferOverflowMode

RATE = 500
OTHER_READ = np.array([1000, 1001, 1002, 1003, 3000, 3001, 3002, 3003], dtype=np.int32)  # angles, speeds
CURRENTS = np.array([5, 6, 7, 8], dtype=np.int32)
PWM = np.array([11000, 11001, 11002, 11003], dtype=np.int32)


def main(duty: float = 0.1, seconds: float = 1.0) -> list[tuple[float, float, float]]:
    card = HIL()
    card.open("qarm_usb", "0")
    rows = []
    try:
        card.set_card_specific_options("j0_mode=1;j1_mode=0;j2_mode=0;j3_mode=0;gripper_mode=0;", MAX_STRING_LENGTH)
        task = card.task_create_reader(RATE, CURRENTS, len(CURRENTS), None, 0, None, 0, OTHER_READ, len(OTHER_READ))
        card.task_set_buffer_overflow_mode(task, BufferOverflowMode.OVERWRITE_ON_OVERFLOW)
        card.task_start(task, Clock.HARDWARE_CLOCK_0, RATE, 2**32 - 1)
        other, amps = np.zeros(len(OTHER_READ)), np.zeros(len(CURRENTS))
        pwm = np.array([duty, 0.0, 0.0, 0.0])
        for k in range(int(seconds * RATE)):
            card.task_read(task, 1, amps, None, None, other)
            card.write(None, 0, None, 0, None, 0, PWM, len(PWM), None, None, None, pwm)
            rows.append((k / RATE, float(other[0]), float(other[4])))
        card.task_stop(task)
        card.task_delete(task)
    except HILError as exc:
        print(f"HIL error: {exc.get_error_message()}", file=sys.stderr)
    finally:
        card.write(None, 0, None, 0, None, 0, PWM, len(PWM), None, None, None, np.zeros(4))  # zero PWM first
        card.close()
    for t, angle, speed in rows[:: RATE // 10]:
        print(f"t {t:5.2f} s  base {angle:+.4f} rad  {speed:+.3f} rad/s")
    return rows


if __name__ == "__main__":
    main(*(float(a) for a in sys.argv[1:3]))
