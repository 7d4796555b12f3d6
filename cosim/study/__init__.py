"""The paper study: Section 4 of Rodríguez & Yu (2012) run, measured and reported.

This package sits on top of the co-simulation engine (``cosim.master``, ``cosim.system``,
``cosim.scenario``, ``cosim.sources``, ``cosim.results``, ``cosim.metrics``,
``cosim.runner``) and the sweeps (``cosim.sweep``); the engine imports nothing from it.

- :mod:`~cosim.study.ablation`: the velocity-level ablation (compensators × learning on /
  frozen / gain-matched PD / PD).
- :mod:`~cosim.study.learning_map`: the "where learning matters" campaign and its ratios.
- :mod:`~cosim.study.identification`: the identification verdict ‖W2φ − M⁻¹‖/‖M⁻¹‖.
- :mod:`~cosim.study.arm_report`: the real-arm (UR5) section.
- :mod:`~cosim.study.plots`: the figures.
- :mod:`~cosim.study.report`, :mod:`~cosim.study.report_findings`,
  :mod:`~cosim.study.report_format`: ``reports/<name>/index.md``, its headline and findings,
  its number formatting.
"""
