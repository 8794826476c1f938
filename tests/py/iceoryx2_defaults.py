"""A foreign process that knows nothing of predator's settings: it opens cnn/output and its event
service with iceoryx2's defaults (open_or_create, as a new user would), as a publisher and a
notifier, writes the file READY, and holds them until SIGTERM.

Usage: iceoryx2_defaults.py READY (instance and prefix from the launcher's environment).
"""

import os
import signal
import sys

import iceoryx2 as iox2

import predator  # only for the payload class and the names

instance = os.environ["PREDATOR_INSTANCE"]
config = iox2.config.default()
config.global_cfg.prefix = iox2.FileName.new(os.environ["PREDATOR_IOX2_PREFIX"])
node = (
    iox2.NodeBuilder.new()
    .config(config)
    .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
    .create(iox2.ServiceType.Ipc)
)
name = iox2.ServiceName.new(f"predator/{instance}/cnn/output")
service = node.service_builder(name).publish_subscribe(predator.CnnOutput).open_or_create()
events = node.service_builder(name).event().open_or_create()
publisher = service.publisher_builder().create()
notifier = events.notifier_builder().create()
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM, signal.SIGINT})
open(sys.argv[1], "w").close()
signal.sigwait({signal.SIGTERM, signal.SIGINT})
notifier.delete()
publisher.delete()
