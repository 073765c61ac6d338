"""``optivelo serve``: a local web page and HTTP API that plan an uploaded course.

:mod:`~optivelo.web.service` plans and renders (no web framework in it),
:mod:`~optivelo.web.worker` runs each solve in a forked process with a time
limit, :mod:`~optivelo.web.app` is the Starlette application (the ``web``
extra: ``pip install 'optivelo[web]'``), and ``static/index.html`` the page.
Nothing here is imported by the command line until ``optivelo serve`` runs.
"""
