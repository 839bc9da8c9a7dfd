"""gustcli.uncertainty"""
