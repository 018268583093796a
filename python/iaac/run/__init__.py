"""Running the daemon (``iaac run``): the configuration front (:mod:`iaac.run.config`), the
supervisor (:mod:`iaac.run.supervisor`) around the engine adapter (:mod:`iaac.run.engine`), the
control API (:mod:`iaac.run.api`, its socket rules in :mod:`iaac.run.sockets`), the telemetry
file (:mod:`iaac.run.telemetry`), the summary (:mod:`iaac.run.summary`) and the live status
(:mod:`iaac.run.status`)."""
