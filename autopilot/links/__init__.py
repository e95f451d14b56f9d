"""The sensor links: the lockstep TCP client to the SITL and the sensor board's UART."""
