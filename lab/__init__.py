"""The lab: experiments, benchmarks, synthetic pilots, batch physics, plots, demos, emulated
devices and measurement tools. It imports the product (schemas, services, dashboards); the product
never imports it."""
