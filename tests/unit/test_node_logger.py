"""vdp_plant.node_logger: the loop nodes' lines are rclpy's lines, caller included."""

import os
import subprocess
import sys
import textwrap

# Every field rcutils can print of a line, the caller's among them.
FORMAT = '[{severity}] [{name}] {function_name} {file_name}:{line_number}: {message}'

SCRIPT = textwrap.dedent('''
    from rclpy.impl.rcutils_logger import RcutilsLogger
    from vdp_plant.node_logger import NodeLogger

    def report(logger, i):
        logger.info(f'info {i}')
        logger.warning(f'warning {i}')
        (logger.error if i else logger.info)(f'chosen {i}')
        logger.debug('not shown: below the level')
        logger.log(f'by log {i}', 30)
        for j in range(2):
            logger.info(f'once {i} {j}', once=True)  # rclpy's filter: the first only

    for i in range(2):
        for logger in (RcutilsLogger('vdp_check'), NodeLogger('vdp_check')):
            report(logger, i)
''')


def test_a_line_is_rclpys_line_with_the_same_caller():
    env = {**os.environ, 'RCUTILS_CONSOLE_OUTPUT_FORMAT': FORMAT,
           'RCUTILS_COLORIZED_OUTPUT': '0'}
    done = subprocess.run([sys.executable, '-c', SCRIPT], env=env, capture_output=True,
                          text=True, timeout=60, check=True)
    lines = done.stderr.splitlines()
    # Each round: rclpy's logger's lines, then the same from NodeLogger.
    rounds = [lines[i:i + len(lines) // 4] for i in range(0, len(lines), len(lines) // 4)]
    assert len(lines) == 4 * 5, lines  # not the debug line, the once line once
    assert rounds[0] == rounds[1] and rounds[2] == rounds[3], lines
    where = f"report {os.path.abspath('<string>')}"
    assert rounds[0][0] == f'[INFO] [vdp_check] {where}:6: info 0', rounds[0][0]
    assert rounds[2][2] == f'[ERROR] [vdp_check] {where}:8: chosen 1', rounds[2][2]
    assert rounds[0][3] == f'[WARN] [vdp_check] {where}:10: by log 0', rounds[0][3]
    assert rounds[0][4] == f'[INFO] [vdp_check] {where}:12: once 0 0', rounds[0][4]
