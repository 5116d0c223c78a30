/* port_host: the host stand-ins for the ATmega128 port (tests only). */
