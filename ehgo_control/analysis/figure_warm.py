"""The figure pool's forkserver preload (analysis.figure_pool): matplotlib, the figures' module, their fonts,
mathtext and PNG writer loaded once, before the workers are forked from it, so that no worker pays for them."""

from ehgo_control.analysis.figures import warm_up

warm_up()
