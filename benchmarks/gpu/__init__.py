"""Checks that need an accelerator (``make gpu-check``); kept out of ``make bench``'s runner."""
