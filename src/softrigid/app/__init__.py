"""Applications: the command line, the demo, the paper reproduction and plotting."""
