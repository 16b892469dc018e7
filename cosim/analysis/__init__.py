"""Analysis of recorded runs: the Chapter 5 metrics, the HTML comparison report and the demo
job that produces both."""
