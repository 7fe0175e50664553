"""Scripted test sequences: steps, measurements with limits, verdicts, reports (issue 11).

Building blocks so far: :mod:`rig.sequence.errors`, :mod:`rig.sequence.expr` (conditions and
expressions), :mod:`rig.sequence.measure` (online measurements with limits),
:mod:`rig.sequence.verdict`, :mod:`rig.sequence.records`, :mod:`rig.sequence.junit`,
:mod:`rig.sequence.report`.
"""
