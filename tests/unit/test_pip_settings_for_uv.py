"""scripts/setup gives uv pip's settings of where packages come from."""

import os
import runpy
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / 'scripts' / 'pip_settings_for_uv.py'


def test_the_variables_win_over_the_files_and_the_install_section_over_global():
    pip_settings = runpy.run_path(str(SCRIPT))['pip_settings']
    listed = "\n".join([
        ":env:.find-links='/from/env'",
        "global.find-links='/from/global'",
        "install.index-url='https://mirror/simple'",
        "global.index-url='https://other/simple'",
        "download.constraint='/not/for/install.txt'",
        "global.timeout='60'"])
    assert pip_settings(listed) == {'find-links': '/from/env',
                                    'index-url': 'https://mirror/simple'}


def test_pips_own_reading_of_its_variables_comes_out_as_uvs():
    env = {key: value for key, value in os.environ.items() if not key.startswith('PIP_')}
    env.update(PIP_CONFIG_FILE=os.devnull,  # no configuration file but these variables
               PIP_INDEX_URL='https://mirror.example/simple',
               PIP_EXTRA_INDEX_URL='file:///a/simple file:///b/simple',
               PIP_FIND_LINKS='/wheels /more-wheels', PIP_TRUSTED_HOST='mirror.example')
    printed = subprocess.run([sys.executable, str(SCRIPT)], env=env, capture_output=True,
                             text=True, check=True).stdout
    assert sorted(printed.splitlines()) == [
        "export UV_DEFAULT_INDEX=https://mirror.example/simple",
        "export UV_FIND_LINKS=/wheels,/more-wheels",
        "export UV_INDEX='file:///a/simple file:///b/simple'",
        "export UV_INSECURE_HOST=mirror.example"]
