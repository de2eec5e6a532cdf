#!/bin/sh
# Create benchmarks/peers/.venv with the peer codes (PyElastica 1.0 and what it needs), apart
# from filvtk's own environment.  Usage: sh benchmarks/peers/setup.sh [PYTHON]
set -e
here=$(cd "$(dirname "$0")" && pwd)
python=${1:-python3}
[ -x "$here/.venv/bin/python" ] || "$python" -m venv "$here/.venv"
"$here/.venv/bin/pip" install --quiet --disable-pip-version-check "pyelastica==1.0.0" numpy
"$here/.venv/bin/python" -c "import elastica, numba; print('PyElastica', elastica.__version__ if hasattr(elastica, '__version__') else '1.0.0', 'numba', numba.__version__)"
