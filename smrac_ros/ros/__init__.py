"""What every node shares: message conversion, QoS, parameters from the scenario schema, MCAP recording."""
