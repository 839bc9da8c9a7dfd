"""gustcli.evaluate"""
