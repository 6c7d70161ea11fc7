"""Studies on top of the simulator: what the thesis and the later work measured with it.

* :mod:`bioloid.studies.scenarios` and :mod:`bioloid.studies.report`: the chapter-6
  scenario suite and the thesis-vs-ours report;
* :mod:`bioloid.studies.hangtest`: the hanging experiment in simulation, and the
  controllers designed on its identification;
* the Monte Carlo: :mod:`~bioloid.studies.draws` (what a sample perturbs),
  :mod:`~bioloid.studies.montecarlo` (one sample, a run, its CSV rows),
  :mod:`~bioloid.studies.engine` (local processes or Dask, for any job),
  :mod:`~bioloid.studies.basin` (basin sweeps) and :mod:`~bioloid.studies.recovery`
  (recovery bounds).
"""
