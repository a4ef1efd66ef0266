"""deltatune: tune, certify and fit NPD-SMC gains for Delta parallel robots, from Python (docs/python.md).

The library's jobs (simulate, certify, margins, tune, fit, falsify) with numpy arrays; every document a job returns
as a dict is the JSON the command line's --json prints for the same inputs. Units are SI (joint side) throughout.
"""
from ._deltatune import *  # noqa: F401,F403
from ._deltatune import __version__  # noqa: F401
