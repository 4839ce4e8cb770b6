"""Figures and animations of ballbotnav's result objects (the only package that imports matplotlib).

Every ``plot_*`` function takes in-memory objects (primitive sets, policies,
libraries, plan trees, runs), draws into a given matplotlib ``ax`` or a new
detached figure with an Agg canvas (never pyplot's global state), and returns
the :class:`matplotlib.figure.Figure`. :func:`save_figure` writes PNG, SVG or
PDF by suffix; :func:`animate_run` and :func:`save_animation` make a GIF (or
MP4, with ffmpeg) of a run.

=======================  ==============================================  ===========
function                 shows                                           paper
=======================  ==============================================  ===========
plot_primitives          primitives' XY paths on the grid of d           Fig. 3a
plot_primitive_families  one panel per maneuver family, each line named  Fig. 3a
plot_policy_domains      XY shadows of D(t), D'(t), centre path          Fig. 3b
plot_library             instance start points, coverage per grid        §IV-A
plot_graph               graph nodes at start centres, links, degree     §IV-B
plot_tree                optimal paths, cost-to-go, unreached space      Fig. 4
plot_run                 trajectories, domains, events over the map      Figs. 5, 7, 8
plot_body_angles         roll, pitch, lean reference vs time             Figs. 6, 9
animate_run              robot disc, active domain, trail, lean, clock   video
=======================  ==============================================  ===========

Every figure shares one style (:mod:`ballbotnav.plotting.style`): the
Okabe–Ito colour-blind-safe palette, one set of font sizes, legends beside
the data (never over the map), units on every axis and titles in words.
"""

from ballbotnav.plotting.angles import plot_body_angles
from ballbotnav.plotting.animation import RunAnimation, animate_run, save_animation
from ballbotnav.plotting.domains import plot_policy_domains
from ballbotnav.plotting.graph import plot_graph
from ballbotnav.plotting.library import plot_library
from ballbotnav.plotting.primitives import plot_primitive_families, plot_primitives
from ballbotnav.plotting.run_data import ForceLike, RunLike
from ballbotnav.plotting.runs import plot_run
from ballbotnav.plotting.save import FIGURE_FORMATS, save_figure
from ballbotnav.plotting.tree import plot_tree

__all__ = [
    "FIGURE_FORMATS",
    "ForceLike",
    "RunAnimation",
    "RunLike",
    "animate_run",
    "plot_body_angles",
    "plot_graph",
    "plot_library",
    "plot_policy_domains",
    "plot_primitive_families",
    "plot_primitives",
    "plot_run",
    "plot_tree",
    "save_animation",
    "save_figure",
]
