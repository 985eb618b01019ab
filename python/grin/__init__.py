"""grin: light transport in media with a continuously varying refractive index.

The pure-Python part of the package: charts of benchmark results (grin.charts). The compiled
module and the VTK layer build on the same package.
"""

__version__ = "0.1.0"
