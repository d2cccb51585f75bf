import httpx


def test_health_and_start_page(server):
    r = httpx.get(server.base_url + "/api/health")
    assert r.status_code == 200 and r.json()["status"] == "ok"
    r = httpx.get(server.base_url + "/")
    assert r.status_code == 200 and "aclab" in r.text
