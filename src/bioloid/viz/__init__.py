"""Pictures of bioloid's results: plots, videos and a browser 3D viewer.

The modules are imported on demand (MuJoCo, plotly and matplotlib are only loaded when a
picture is made):

* :mod:`bioloid.viz.plots`: figures of trajectories, identification fits and Monte Carlo
  outcomes, readable on paper;
* :mod:`bioloid.viz.video`: :func:`~bioloid.viz.video.render_video`, a MuJoCo offscreen
  rendering of a trajectory to ``.mp4`` or ``.gif``;
* :mod:`bioloid.viz.html`: :func:`~bioloid.viz.html.write_html`, one self-contained page
  playing the motion in 3D beside plots of the joint angles and torques;
* :mod:`bioloid.viz.progress`: :func:`~bioloid.viz.progress.progress`, a progress bar on a
  terminal that stays quiet in a pipe.
"""
