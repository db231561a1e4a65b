"""armpc: ARMarkov model predictive control (Kamrunnahar 2001) from Python.

The compiled module _armpc wraps the armpc core: models (transfer functions, ARMarkov models,
model files), identification (least squares, recursive least squares, AUDI, ERA, the C
polynomial), controller design, closed-loop simulation of simulation files, analysis (LQG
curve, rho_rb, the certificate with its level) and the constrained move solver. Arrays are
numpy; signals are rows x samples. Core errors raise DesignError or ConfigError (both
ValueError) with the core's message.
"""
from ._armpc import *  # noqa: F401,F403
from ._armpc import DesignError, ConfigError, __doc__ as _core_doc  # noqa: F401

__version__ = "@PROJECT_VERSION@"
