"""The Rerun sink: the only package that imports rerun (rerun-sdk 0.41).

Modules: :mod:`.options` (flags and :class:`RerunOptions`, no rerun import), :mod:`.session`
(recording and main sink), :mod:`.sink` (:class:`RerunSink`), :mod:`.paths` (entity paths),
:mod:`.blueprint` (viewer layout), :mod:`.static`, :mod:`.heatmap`, :mod:`.audio`,
:mod:`.live` (``sslviz live``'s series), :mod:`.live_checks` (its array checks),
:mod:`.decisions` (the post-filter's states), :mod:`.mislocalized` (the WARN texts and marks),
:mod:`.truths` (per-source truths), :mod:`.tracks` (``--sources`` > 1), :mod:`.check`,
:mod:`.check_paths` and :mod:`.check_report` (``sslviz check --save``), :mod:`.arrow` (columns
built for 0.41's layout), :mod:`.style` and :mod:`.screenshot`. Import names from their
modules; importing this package (as ``from sslviz.sinks.rerun.options import ...`` does) must
not import rerun (~0.4 s).
"""
