"""smcgen: robot model -> closed-form dynamics -> embedded C for N-SSOTSMC + TDE."""

__version__ = "0.1.0"
