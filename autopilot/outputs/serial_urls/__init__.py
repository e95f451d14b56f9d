"""pySerial URL handlers of our own (``serial.protocol_handler_packages``, pySerial's way to add
a scheme): ``unix://`` (protocol_unix.py). ``open_port`` registers this package."""
