"""Scripted test sequences: steps, measurements with limits, verdicts, reports (issue 11).

- :mod:`rig.sequence.case`: the Python API (:class:`~rig.sequence.case.Case`) driving a rig;
- :mod:`rig.sequence.file`: ``*.seq.yaml`` files (load, parameter grid, run a case);
- :mod:`rig.sequence.expr`: conditions and expressions (checked, never ``eval``);
- :mod:`rig.sequence.measure`: online measurements with limits;
- :mod:`rig.sequence.verdict`, :mod:`rig.sequence.records`: verdicts and records;
- :mod:`rig.sequence.junit`, :mod:`rig.sequence.report`: JUnit XML and the HTML report;
- :mod:`rig.sequence.pytest_plugin`: pytest collects ``*.seq.yaml``; :mod:`rig.cli.test`: ``rig test``.
"""
