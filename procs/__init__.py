"""One module per process; each is a thin loop wiring pure logic to the bus."""
