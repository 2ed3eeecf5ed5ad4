# Google Benchmark programs (speed issue).
