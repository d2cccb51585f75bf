def square_with_progress(progress, n):
    for i in range(n):
        progress(i / n, f"step {i}")
    return n * n


def fail_with(progress, message):
    raise ValueError(message)
