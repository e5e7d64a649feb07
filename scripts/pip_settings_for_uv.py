"""Print, as shell `export` lines, pip's settings of where packages come from (its
configuration files and PIP_* variables, as `pip config list` gives them) in the
variables uv reads: uv reads none of pip's configuration, and a machine whose packages
come from a mirror or a local folder must set uv up as it has pip."""

import shlex
import subprocess
import sys

# pip's setting: uv's variable, and how uv separates a list of values.
UV_VARIABLES = {
    'index-url': ('UV_DEFAULT_INDEX', ' '),
    'extra-index-url': ('UV_INDEX', ' '),
    'find-links': ('UV_FIND_LINKS', ','),
    'constraint': ('UV_CONSTRAINT', ' '),
    'trusted-host': ('UV_INSECURE_HOST', ' '),
    'no-index': ('UV_NO_INDEX', ' '),
    'cert': ('SSL_CERT_FILE', ' '),
}
PRECEDENCE = {'global': 0, 'install': 1, ':env:': 2}  # pip's: the variables win


def pip_settings(listed: str) -> dict[str, str]:
    """{setting: value} of `pip config list`'s lines (`global.find-links='/x'`)."""
    found = []
    for line in listed.splitlines():
        key, _, value = line.partition('=')
        section, _, name = key.rpartition('.')
        if section in PRECEDENCE and name in UV_VARIABLES:
            found.append((PRECEDENCE[section], name, ' '.join(shlex.split(value))))
    return {name: value for _, name, value in sorted(found)}


def main():
    listed = subprocess.run([sys.executable, '-m', 'pip', 'config', 'list'],
                            capture_output=True, text=True, check=True).stdout
    for name, value in pip_settings(listed).items():
        variable, separator = UV_VARIABLES[name]
        print(f'export {variable}={shlex.quote(separator.join(value.split()))}')


if __name__ == '__main__':
    main()
