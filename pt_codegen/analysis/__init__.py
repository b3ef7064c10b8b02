"""What is said about a design: the Lyapunov and sampled-data gain conditions, performance
metrics, and the reports and plots built from them."""
