"""One host/port rule for the API, the viewer and the Foxglove bridge (services/settings.py
reads the variables, services/address.py makes the URL)."""

from __future__ import annotations

import pytest

from services.address import Address
from services.api.config import ApiConfigError, load_api_config
from services.foxglove_live.config import FoxgloveConfigError, load_foxglove_config
from services.settings import Settings, SettingsError
from services.viewer.config import ViewerConfigError, load_viewer_config

LOADERS = [("API", load_api_config, ApiConfigError, 8000),
           ("VIEWER", load_viewer_config, ViewerConfigError, 8080),
           ("FOXGLOVE", load_foxglove_config, FoxgloveConfigError, 8765)]


@pytest.mark.parametrize(("name", "load", "error", "default"), LOADERS)
def test_every_server_reads_its_address_by_the_same_rule(name, load, error, default):
    assert (load({}).host, load({}).port) == ("127.0.0.1", default)
    empty = load({f"FLYALONG_{name}_HOST": "", f"FLYALONG_{name}_PORT": ""})
    assert (empty.host, empty.port) == ("127.0.0.1", default)  # empty is unset
    assert load({f"FLYALONG_{name}_PORT": "0"}).port == 0  # any free port, everywhere
    assert load({f"FLYALONG_{name}_HOST": "0.0.0.0"}).url.split("://")[1] == f"127.0.0.1:{default}"
    for bad, says in (("x", "expected a port number, got 'x'"), ("65536", "65536 is not a port"),
                      ("-1", "-1 is not a port")):
        with pytest.raises(error, match=f"^FLYALONG_{name}_PORT: {says}"):
            load({f"FLYALONG_{name}_PORT": bad})


@pytest.mark.parametrize(("host", "url", "loopback"), [
    ("127.0.0.1", "http://127.0.0.1:9", True), ("0.0.0.0", "http://127.0.0.1:9", False),
    ("::", "http://[::1]:9", False), ("::1", "http://[::1]:9", True),
    ("localhost", "http://localhost:9", True), ("192.0.2.7", "http://192.0.2.7:9", False),
    ("example.org", "http://example.org:9", False),
])
def test_the_url_a_person_opens(host, url, loopback):
    a = Address(host, 9)
    assert a.url() == url and a.loopback is loopback
    assert a.url("ws").startswith("ws://")


def test_the_error_is_a_value_error_naming_the_variable():
    with pytest.raises(SettingsError, match="FLYALONG_PLAYBACK_PORT") as err:
        Settings.from_env({"FLYALONG_PLAYBACK_PORT": "http"})
    assert isinstance(err.value, ValueError)
