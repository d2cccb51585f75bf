from backend.jobs import JobManager
from tests.unit import jobs_fixtures as fx


def test_job_reports_progress_and_result():
    jm = JobManager()
    job = jm.submit("square", fx.square_with_progress, n=7)
    done = jm.wait(job.id, timeout=60)
    assert done.status == "done" and done.result == 49 and done.progress == 1.0
    jm.shutdown()


def test_failing_job_reports_the_error():
    jm = JobManager()
    job = jm.submit("fail", fx.fail_with, message="no intentional segments in dataset")
    done = jm.wait(job.id, timeout=60)
    assert done.status == "failed" and "no intentional segments" in done.error
    jm.shutdown()
