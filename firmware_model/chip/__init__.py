"""The MC9S12XDP512 as the firmware sees it: its registers and peripherals, each with the data sheet's
behaviour and cycle costs, and nothing of the application that runs on it."""
