"""The monitor service: ELBO of the state stream, disturbance detection, cadence response."""
