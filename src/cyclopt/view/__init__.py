"""``cyclopt view``: a design in the browser, live on the full task (issue 27; docs/view.md).

An app layer, below the command line and above the study layer: :mod:`~cyclopt.view.open`
reads the design, the task and the study's case through the study layer;
:mod:`~cyclopt.view.session` holds the design under edit, its history and its live numbers
(:mod:`~cyclopt.view.live`, one instrument's evaluation on the full task; :mod:`~cyclopt.view.fields`,
the editable fields and their bounds); :mod:`~cyclopt.view.optimise` runs the study's optimiser in
the background; :mod:`~cyclopt.view.app` (Starlette) and :mod:`~cyclopt.view.server` (uvicorn,
local binding) serve it. Starlette and uvicorn are imported only by the last two, when the view runs
(the ``view`` extra).
"""
