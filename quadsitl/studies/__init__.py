"""The studies and analyses: the paper's reproduction, the embedded study, the loop-rate study, the tuning
of B^ for a rate, the firmware's resource report, the paper's figures."""
