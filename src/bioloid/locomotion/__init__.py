"""Locomotion: the humanoid's walking controller goes here.

An empty room for now (docs/architecture.md): the walk will be a controller of
:mod:`bioloid.control`'s protocol plus a :class:`bioloid.simulation.task.Task` of its own
(what "fell" means for a walker, its set point), run by the same closed loop as the
gymnast's handstand. It may import from control/robots and below, never from simulation.
"""
