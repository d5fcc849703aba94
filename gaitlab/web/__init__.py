"""The lab's live view: a page for a running job (``web.enabled=true``) or recorded runs (``gaitlab serve``).

:mod:`.state` turns trial events into what the page draws, :mod:`.server` serves it (Starlette
on uvicorn, server-sent events, token and CSRF checks), :mod:`.live` feeds it from a run in this
process and routes its buttons to the run's operator, :mod:`.follow` follows records on disk.
The page itself (``static/``) draws with uPlot, shipped inside the package (MIT, its licence
beside it): the lab network may have no internet.
"""
