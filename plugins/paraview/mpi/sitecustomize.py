# For pvbatch under mpiexec (docs/paraview.md): every process loads GrinPlugin.py with ParaView's
# Python-plugin loader, which imports inspect.getargspec, gone in Python 3.11. load_grin.py
# patches it in the process that runs the script only; with this folder on PYTHONPATH the
# other processes get the same patch when their Python starts.
import inspect

if not hasattr(inspect, "getargspec"):
    inspect.getargspec = inspect.getfullargspec
