"""Loads the grin ParaView plugin (GrinPlugin.py, next to this file) into ParaView 5.11.

    paraview --script=plugins/paraview/load_grin.py       # the GUI: Filters > grin > Grin Ray Tracer
    pvpython plugins/paraview/load_grin.py                # or exec(open(...).read()) in pvpython

ParaView 5.11's Python-plugin loader imports inspect.getargspec, which Python 3.11 removed: put
it back (as getfullargspec, whose first field is the same argument list) before LoadPlugin.
Run without __file__, it looks in $GRIN_ROOT, else in the current folder, for plugins/paraview/.
"""
import inspect
import os

if not hasattr(inspect, "getargspec"):
    inspect.getargspec = inspect.getfullargspec

from paraview.simple import LoadPlugin  # noqa: E402

try:
    _here = os.path.dirname(os.path.abspath(__file__))
except NameError:  # run without a file name: $GRIN_ROOT, else the current folder (the repository)
    _here = os.path.join(os.environ.get("GRIN_ROOT", os.getcwd()), "plugins", "paraview")
LoadPlugin(os.path.join(_here, "GrinPlugin.py"), ns=globals())
