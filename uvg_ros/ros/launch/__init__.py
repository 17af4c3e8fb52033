"""``uvg-ros run``: the launcher (``launcher``), the run's domain (``domain``), the
nodes' processes (``supervision``) and the run's summary (``summary``)."""
