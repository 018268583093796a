"""The emulated devices: the EtherCAT arm served to any MainDevice (:mod:`iaac.emulate.ethercat`,
ecat-sim in Rust) and the F/T sensor over CAN (:mod:`iaac.emulate.can`)."""
