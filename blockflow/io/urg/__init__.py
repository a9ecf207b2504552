"""The Hokuyo URG-04LX over SCIP 2.0: `scip` (codec and framer), `scan` (a decoded scan),
`transport` (serial/pty, TCP), `client` (request/reply, handshake), `driver` (the threaded
scan reader), `clock` (the injected host clock) and `block` (the `laser_scanner` block)."""
