"""Run logs and viewing (issue 4): MCAP log writer/reader, the rerun layout, the live view.

- :mod:`.schema`   protobuf schemas built at run time and the bulk message encoders
- :mod:`.mcap_log` the chunked MCAP writer and the salvaging reader
- :mod:`.layout`   the one rerun blueprint, the vehicle geometry and the magnified poses
- :mod:`.live`     the live rerun sink and the local (127.0.0.1) viewer server
- :mod:`.pace`     holding the live stream back to wall time (``--pace``)
"""
